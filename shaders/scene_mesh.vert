#version 330 core
// The fused mesh, in world coordinates, with its vertex colours.
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 color;
uniform mat4 view;
uniform mat4 projection;
out vec3 view_position;
out vec3 vertex_color;
void main() {
  vec4 p = view * vec4(position, 1.0);
  view_position = p.xyz;
  vertex_color = color;
  gl_Position = projection * p;
}
