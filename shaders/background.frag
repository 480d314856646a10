#version 330 core
// The camera's own picture behind everything, at the depth the sensor
// measured (or the fused model where it measured nothing), so that real
// things in front of a virtual object hide it. The images arrive top row
// first, hence the flipped v.
in vec2 uv;
uniform sampler2D color_image;
uniform sampler2D depth_image;  // metres along the camera's z; 0 where unknown
uniform bool has_depth;
uniform float proj_a;  // projection[10] and projection[14]: window depth of eye
uniform float proj_b;  // distance d is 0.5 * (-proj_a + proj_b / d) + 0.5
out vec4 frag_color;
void main() {
  vec2 t = vec2(uv.x, 1.0 - uv.y);
  frag_color = vec4(texture(color_image, t).rgb, 1.0);
  float d = has_depth ? texture(depth_image, t).r : 0.0;
  gl_FragDepth = d > 0.0 ? clamp(0.5 * (-proj_a + proj_b / d) + 0.5, 0.0, 1.0) : 1.0;
}
