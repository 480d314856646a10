#version 330 core
#extension GL_ARB_conservative_depth : enable
// The nearest fluid surface: each sprite is a sphere; its front point's
// distance along the view axis goes out (linear, metres), and the depth
// test keeps the nearest. Behind the scene (the real world or an object):
// hidden.
#ifdef GL_ARB_conservative_depth
layout(depth_greater) out float gl_FragDepth;  // never nearer than the sprite (fluid_sprite.vert)
#endif
flat in vec3 eye_center;
uniform mat4 projection;
uniform float radius;
uniform sampler2D scene_depth;
out float eye_depth;
void main() {
  vec2 d = gl_PointCoord * 2.0 - 1.0;
  float r2 = dot(d, d);
  if (r2 > 1.0) discard;
  float z = eye_center.z + radius * sqrt(1.0 - r2);
  float depth = 0.5 * (projection[2][2] * z + projection[3][2]) / -z + 0.5;
  if (depth >= texelFetch(scene_depth, ivec2(gl_FragCoord.xy), 0).r) discard;
  gl_FragDepth = depth;
  eye_depth = -z;
}
