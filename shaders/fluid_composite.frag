#version 330 core
// The fluid over the rest of the picture (van der Laan et al. 2009): normals
// from the smoothed depth, the picture behind seen through it (refracted,
// attenuated by Beer-Lambert over the thickness crossed), the fused room
// reflected from a cube map by Fresnel, and a highlight. Where there is no
// fluid the picture passes through.
in vec2 uv;
uniform sampler2D scene_color;
uniform sampler2D scene_depth;
uniform sampler2D fluid_depth;  // smoothed linear eye depth, 0 = no fluid
uniform sampler2D thickness;    // metres of fluid along the ray (possibly at a lower resolution)
uniform samplerCube environment;
uniform bool has_environment;
uniform mat4 projection;
uniform mat3 eye_to_world;
uniform vec3 absorption;   // Beer-Lambert coefficients per colour channel, 1/m
uniform vec3 fluid_color;  // scattered colour where the fluid is thick
uniform float refraction;  // offset of the refracted background, in uv per metre of thickness
uniform float reflection;  // scale of the Fresnel reflection
uniform float film;        // thickness (m) below which the surface reflects less: a lone drop's normals are noise
out vec4 frag_color;

vec3 eye_position(ivec2 p, float d) {
  vec2 ndc = (vec2(p) + 0.5) / vec2(textureSize(fluid_depth, 0)) * 2.0 - 1.0;
  return vec3((ndc.x + projection[2][0]) * d / projection[0][0], (ndc.y + projection[2][1]) * d / projection[1][1], -d);
}

void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  float d = texelFetch(fluid_depth, p, 0).r;
  vec3 behind = texelFetch(scene_color, p, 0).rgb;
  if (d <= 0.0) {
    frag_color = vec4(behind, 1.0);
    gl_FragDepth = texelFetch(scene_depth, p, 0).r;
    return;
  }
  vec3 e = eye_position(p, d);
  // Of the two differences along each axis, the smaller: no normals bent over
  // the fluid's silhouette.
  vec3 dx1 = eye_position(p + ivec2(1, 0), texelFetch(fluid_depth, p + ivec2(1, 0), 0).r) - e;
  vec3 dx0 = e - eye_position(p - ivec2(1, 0), texelFetch(fluid_depth, p - ivec2(1, 0), 0).r);
  vec3 dy1 = eye_position(p + ivec2(0, 1), texelFetch(fluid_depth, p + ivec2(0, 1), 0).r) - e;
  vec3 dy0 = e - eye_position(p - ivec2(0, 1), texelFetch(fluid_depth, p - ivec2(0, 1), 0).r);
  vec3 ddx = abs(dx1.z) < abs(dx0.z) ? dx1 : dx0;
  vec3 ddy = abs(dy1.z) < abs(dy0.z) ? dy1 : dy0;
  vec3 n = normalize(cross(ddx, ddy));
  if (n.z < 0.0) n = -n;
  vec3 v = normalize(-e);

  vec2 here = (vec2(p) + 0.5) / vec2(textureSize(scene_color, 0));
  float t = texture(thickness, here).r;  // filtered: it may be drawn smaller than the frame
  vec2 refracted_uv = here + n.xy * refraction * t;
  vec3 seen = texture(scene_color, clamp(refracted_uv, 0.0, 1.0)).rgb;
  vec3 transmittance = exp(-absorption * t);
  vec3 transmitted = seen * transmittance + fluid_color * (1.0 - transmittance);

  float body = 1.0 - exp(-t / film);
  float fresnel = body * (0.02 + 0.98 * pow(1.0 - max(dot(n, v), 0.0), 5.0));
  vec3 reflected = has_environment ? texture(environment, eye_to_world * reflect(-v, n)).rgb : vec3(0.6, 0.65, 0.7);
  vec3 l = normalize(vec3(0.3, 0.8, 0.5));
  float highlight = pow(max(dot(reflect(-l, n), v), 0.0), 60.0);
  frag_color = vec4(mix(transmitted, reflected, clamp(reflection * fresnel, 0.0, 1.0)) + vec3(0.5 * reflection * body * highlight), 1.0);
  vec4 clip = projection * vec4(e, 1.0);
  gl_FragDepth = 0.5 * clip.z / clip.w + 0.5;
}
