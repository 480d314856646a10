#version 330 core
// Copies the composited picture and its depth to the output.
in vec2 uv;
uniform sampler2D scene_color;
uniform sampler2D scene_depth;
out vec4 frag_color;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  frag_color = vec4(texelFetch(scene_color, p, 0).rgb, 1.0);
  gl_FragDepth = texelFetch(scene_depth, p, 0).r;
}
