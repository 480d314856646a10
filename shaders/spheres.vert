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
void main() {
  vec4 p = view * vec4(position, 1.0);
  particle_color = color;
  eye_center = p.xyz;
  gl_Position = projection * p;
  gl_PointSize = max(2.0, 2.0 * radius * point_scale / max(-p.z, 1e-3));
}
