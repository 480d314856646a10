#version 330 core
#extension GL_ARB_conservative_depth : enable
// A sphere lit from the eye, at the depth of its surface so that it meets
// other geometry where the sphere would.
#ifdef GL_ARB_conservative_depth
layout(depth_greater) out float gl_FragDepth;  // never nearer than the sprite (spheres.vert)
#endif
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
  float z = eye_center.z + radius * nz;
  gl_FragDepth = 0.5 * (projection[2][2] * z + projection[3][2]) / -z + 0.5;
  frag_color = vec4(particle_color * (0.4 + 0.6 * nz), 1.0);
}
