#version 330 core
// A sphere lit from the eye, at the depth of its surface so that it meets
// other geometry where the sphere would.
in vec3 particle_color;
flat in vec3 eye_center;
uniform mat4 projection;
uniform float radius;
out vec4 frag_color;
void main() {
  vec2 d = gl_PointCoord * 2.0 - 1.0;
  float r2 = dot(d, d);
  if (r2 > 1.0) discard;
  float nz = sqrt(1.0 - r2);
  vec4 clip = projection * vec4(eye_center + radius * vec3(d.x, -d.y, nz), 1.0);
  gl_FragDepth = 0.5 * clip.z / clip.w + 0.5;
  frag_color = vec4(particle_color * (0.4 + 0.6 * nz), 1.0);
}
