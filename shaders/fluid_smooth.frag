#version 330 core
// One direction of a separable bilateral filter of the fluid's depth: the
// spheres' bumps smooth into a surface, while depth steps (one part of the
// fluid in front of another) stay. The kernel spans a few particle radii on
// screen, whatever the distance.
in vec2 uv;
uniform sampler2D depth_in;  // linear eye depth, 0 where no fluid
uniform ivec2 direction;
uniform float radius_px_at_1m;  // one particle radius in pixels at 1 m
uniform float depth_sigma;      // metres
out float depth_out;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  float d0 = texelFetch(depth_in, p, 0).r;
  if (d0 <= 0.0) {
    depth_out = 0.0;
    return;
  }
  float sigma = clamp(3.0 * radius_px_at_1m / d0, 1.0, 16.0);
  int reach = int(ceil(2.0 * sigma));
  ivec2 size = textureSize(depth_in, 0);
  float sum = 0.0, weights = 0.0;
  for (int i = -reach; i <= reach; ++i) {
    ivec2 q = clamp(p + i * direction, ivec2(0), size - 1);
    float d = texelFetch(depth_in, q, 0).r;
    if (d <= 0.0) continue;
    float dz = (d - d0) / depth_sigma;
    float w = exp(-float(i * i) / (2.0 * sigma * sigma) - dz * dz);
    sum += w * d;
    weights += w;
  }
  depth_out = sum / weights;
}
