#version 330 core
// Particles as screen-facing spheres of the particle radius (the debug view
// of every object, and what a viewer without the objects' shapes draws).
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 color;
uniform mat4 view;
uniform mat4 projection;
uniform float radius;       // metres
uniform float point_scale;  // pixels per metre at unit depth
out vec3 particle_color;
flat out vec3 eye_center;
float window_depth(float z) {  // 0..1, from the projection's z row
  return 0.5 * (projection[2][2] * z + projection[3][2]) / max(-z, 1e-6) + 0.5;
}
void main() {
  vec4 p = view * vec4(position, 1.0);
  particle_color = color;
  eye_center = p.xyz;
  gl_Position = projection * p;
  // At the sphere's nearest depth, as fluid_sprite.vert does, so that the
  // depth test rejects hidden spheres before they are shaded.
  gl_Position.z = (2.0 * max(window_depth(p.z + radius), 0.0) - 1.0) * gl_Position.w;
  gl_PointSize = max(2.0, 2.0 * radius * point_scale / max(-p.z, 1e-3));
}
