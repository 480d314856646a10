#version 330 core
// A virtual object's mesh (a rigid body's shape in its body frame, placed by
// the model matrix; or a cloth sheet already in the world) with per-vertex
// normals.
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
uniform mat4 model;
uniform mat4 view;
uniform mat4 projection;
out vec3 view_position;
out vec3 view_normal;
void main() {
  vec4 p = view * model * vec4(position, 1.0);
  view_position = p.xyz;
  view_normal = mat3(view) * mat3(model) * normal;  // rigid: no inverse transpose needed
  gl_Position = projection * p;
}
