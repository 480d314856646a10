#version 330 core
// How much fluid a ray crosses: each sprite adds the chord of its sphere,
// scaled so that the chords of a block of particles add up to the block's
// volume (volume_scale = the volume a particle stands for / the sphere's).
// Additive blending; only what lies in front of the scene counts.
flat in vec3 eye_center;
uniform mat4 projection;
uniform float radius;
uniform float volume_scale;
uniform float to_frame;  // frame pixels per thickness pixel (it may be drawn smaller)
uniform sampler2D scene_depth;
out float thickness;
void main() {
  vec2 d = gl_PointCoord * 2.0 - 1.0;
  float r2 = dot(d, d);
  if (r2 > 1.0) discard;
  float h = sqrt(1.0 - r2);
  float z = eye_center.z + radius * h;
  if (0.5 * (projection[2][2] * z + projection[3][2]) / -z + 0.5 >=
      texelFetch(scene_depth, ivec2(gl_FragCoord.xy * to_frame), 0).r) discard;
  thickness = 2.0 * radius * h * volume_scale;
}
