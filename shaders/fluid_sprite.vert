#version 330 core
// Fluid particles as point sprites, for the depth and thickness passes of
// screen-space fluid rendering (van der Laan, Green and Sainz 2009).
layout(location = 0) in vec3 position;
uniform mat4 view;
uniform mat4 projection;
uniform float radius;       // metres
uniform float point_scale;  // pixels per metre at unit depth
flat out vec3 eye_center;
void main() {
  vec4 p = view * vec4(position, 1.0);
  eye_center = p.xyz;
  gl_Position = projection * p;
  gl_PointSize = max(1.0, 2.0 * radius * point_scale / max(-p.z, 1e-3));
}
