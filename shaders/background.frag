#version 330 core
// The camera's own picture behind everything, at the depth the sensor
// measured (or the fused model where it measured nothing), so that real
// things in front of a virtual object hide it. The images arrive top row
// first, hence the flipped v. The colour is an RGB texture, or its packed
// bytes in a one-channel texture three times as wide, unpacked and
// filtered here (Compositor::ColorUpload says why there are two).
in vec2 uv;
uniform bool packed_color;
uniform sampler2D color_image;  // RGB
uniform sampler2D color_bytes;  // R8, 3 texels a pixel
uniform sampler2D depth_image;  // metres along the camera's z; 0 where unknown
uniform bool has_depth;
uniform ivec2 frame_size;  // pixels drawn
uniform float proj_a;  // projection[10] and projection[14]: window depth of eye
uniform float proj_b;  // distance d is 0.5 * (-proj_a + proj_b / d) + 0.5
out vec4 frag_color;
vec3 pixel(ivec2 p) {
  return vec3(texelFetch(color_bytes, ivec2(3 * p.x, p.y), 0).r, texelFetch(color_bytes, ivec2(3 * p.x + 1, p.y), 0).r,
              texelFetch(color_bytes, ivec2(3 * p.x + 2, p.y), 0).r);
}
vec3 unpacked(vec2 t) {
  ivec2 size = textureSize(color_bytes, 0) / ivec2(3, 1);
  if (size == frame_size) return pixel(ivec2(t * vec2(size)));
  // Bilinear between the four nearest pixels, as texture() filters the RGB texture.
  vec2 q = t * vec2(size) - 0.5;
  ivec2 a = ivec2(floor(q));
  vec2 f = q - vec2(a);
  ivec2 lo = clamp(a, ivec2(0), size - 1), hi = clamp(a + 1, ivec2(0), size - 1);
  return mix(mix(pixel(lo), pixel(ivec2(hi.x, lo.y)), f.x), mix(pixel(ivec2(lo.x, hi.y)), pixel(hi), f.x), f.y);
}
void main() {
  vec2 t = vec2(uv.x, 1.0 - uv.y);
  frag_color = vec4(packed_color ? unpacked(t) : texture(color_image, t).rgb, 1.0);
  float d = has_depth ? texture(depth_image, t).r : 0.0;
  gl_FragDepth = d > 0.0 ? clamp(0.5 * (-proj_a + proj_b / d) + 0.5, 0.0, 1.0) : 1.0;
}
