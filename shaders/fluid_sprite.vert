#version 330 core
// Fluid particles as point sprites, for the depth and thickness passes of
// screen-space fluid rendering (van der Laan, Green and Sainz 2009).
layout(location = 0) in vec3 position;
uniform mat4 view;
uniform mat4 projection;
uniform float radius;       // metres
uniform float point_scale;  // pixels per metre at unit depth
flat out vec3 eye_center;
// The window depth (0..1) of eye-space z, from the projection's z row.
float window_depth(float z) {
  return 0.5 * (projection[2][2] * z + projection[3][2]) / max(-z, 1e-6) + 0.5;
}
void main() {
  vec4 p = view * vec4(position, 1.0);
  eye_center = p.xyz;
  gl_Position = projection * p;
  // The sprite sits at its sphere's nearest depth, so that every fragment's
  // own depth lies behind it: with a conservative-depth layout the depth test
  // then rejects hidden sprites before they are shaded. A sphere that reaches
  // past the near plane sits on it.
  gl_Position.z = (2.0 * max(window_depth(p.z + radius), 0.0) - 1.0) * gl_Position.w;
  gl_PointSize = max(1.0, 2.0 * radius * point_scale / max(-p.z, 1e-3));
}
