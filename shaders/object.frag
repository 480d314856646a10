#version 330 core
// Diffuse and a little specular under a light above and behind the eye. A
// two-sided surface (cloth) turns its normal to the viewer and shows its
// back in its own colour.
in vec3 view_position;
in vec3 view_normal;
uniform vec3 front_color;
uniform vec3 back_color;
uniform bool two_sided;
out vec4 frag_color;
void main() {
  vec3 n = normalize(view_normal);
  vec3 v = normalize(-view_position);
  vec3 base = front_color;
  if (two_sided && !gl_FrontFacing) {
    n = -n;
    base = back_color;
  }
  if (two_sided && dot(n, v) < 0.0) n = -n;
  vec3 l = normalize(vec3(0.3, 0.8, 0.5));
  float diffuse = max(dot(n, l), 0.0);
  float specular = pow(max(dot(reflect(-l, n), v), 0.0), 32.0);
  frag_color = vec4(base * (0.3 + 0.7 * diffuse) + vec3(0.25 * specular), 1.0);
}
