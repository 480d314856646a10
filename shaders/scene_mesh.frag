#version 330 core
// Flat shading from the screen-space derivatives of the position (the mesh
// arrives without normals) under a light at the eye.
in vec3 view_position;
in vec3 vertex_color;
out vec4 frag_color;
void main() {
  vec3 n = normalize(cross(dFdx(view_position), dFdy(view_position)));
  float lambert = abs(dot(n, normalize(-view_position)));
  frag_color = vec4(vertex_color * (0.35 + 0.65 * lambert), 1.0);
}
