#version 330 core
in vec3 particle_color;
out vec4 frag_color;
void main() {
  vec2 d = gl_PointCoord * 2.0 - 1.0;
  float r2 = dot(d, d);
  if (r2 > 1.0) discard;
  float lambert = sqrt(1.0 - r2);  // a sphere lit from the eye
  frag_color = vec4(particle_color * (0.4 + 0.6 * lambert), 1.0);
}
