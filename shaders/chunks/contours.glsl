// Five contour tiers (shading.md 3-5): smoothed lines, gradient compensation,
// visibility fading (paper or screen mode), density and level-of-detail fading.
// Needs u_projectionMatrix, u_dataToView, u_exaggeration, u_valueSource declared
// by the including stage; the vertex stage supplies isoContourScale.
#include <contour_scale>
uniform float u_tierEnabled[5];
uniform float u_tierInterval[5];
uniform float u_tierOffset[5];
uniform float u_tierHalfWidth[5];
uniform float u_tierHalfWidthK[5];
uniform float u_tierSpacing[5];   // distance to the nearest line of an interleaved tier  // u_tierHalfWidth^u_fadeK, so no pow per tier
uniform vec3 u_tierColor[5];
uniform float u_smoothing;
uniform vec3 u_density;         // (enabled, minPx, maxPx)
uniform vec2 u_lodFade;         // (start, end) as fractions of the interval
uniform float u_tileError;

// Coverage 0..1 of up to four tiers at a fragment: interval D, offset o,
// half-thickness d, d^k, line spacing and enabled flag per tier; invPerPx,
// invMeasure, bandPx, vk of the fragment as in isoContours.
vec4 isoTierWeights(float value, vec4 D, vec4 o, vec4 d, vec4 dK, vec4 spacing, vec4 on,
                    float invPerPx, float invMeasure, float bandPx, float vk) {
  // V^k, V = |aQ - aP| / V0 with Q on the band's edge: the band's
  // half-width on screen in pixels (not NDC, so that a thumbnail and a
  // full-screen view show lines of the same weight) over V0.
  vec4 Vk = max(dK * vk, 1e-12);
  vec4 halfPx = d * bandPx / Vk;  // d_eff = d_g / V^k, in pixels
  // A line thinner than a pixel is drawn one pixel wide with its coverage
  // as weight, so it neither vanishes between pixel centres nor aliases.
  vec4 weight = on * min(vec4(1.0), Vk) * min(vec4(1.0), 2.0 * halfPx);
  halfPx = max(halfPx, 0.5);
  // A line is only as right as the tile under it.
  weight *= 1.0 - smoothstep(u_lodFade.x * D, u_lodFade.y * D, vec4(u_tileError));
  // Density: a tier fades out as its lines (with those interleaved with it)
  // crowd closer than maxPx..minPx on screen, or than four..two of their
  // own widths (thick lines zoomed in would otherwise fill the surface).
  // (smoothstep is undefined for equal edges, which the view state allows.)
  float densityTop = max(u_density.z, u_density.y + 1e-6);
  vec4 apartPx = spacing * invPerPx;
  weight *= u_density.x > 0.5
    ? smoothstep(vec4(u_density.y), vec4(densityTop), apartPx) * smoothstep(vec4(2.0), vec4(4.0), apartPx / (2.0 * halfPx))
    : vec4(1.0);
  // Smoothing s, never under one pixel: anti-aliasing at any zoom.
  vec4 s = max(u_smoothing * halfPx, 1.0);
  vec4 x = value - o;
  vec4 r = x - D * round(x / D);
  return (1.0 - smoothstep(halfPx - 0.5 * s, halfPx + 0.5 * s, abs(r) * invMeasure)) * weight;
}

// Composes the tiers 5 -> 1 over a premultiplied colour. value: what is
// contoured; scale: isoContourScale of the vertex stage, interpolated. Must
// be called in uniform control flow (it takes derivatives).
vec4 isoContours(vec4 color, float value, vec4 scale) {
  // The bands lie on the triangle, where the value is linear: the distance of
  // a fragment to a level, in pixels, is |r| over the value's screen gradient,
  // exactly. (Compared in value units with a band sized from the smooth
  // normal, bands spread over whole flat triangles beside a steep vertex: the
  // coasts of coarse grids turned solid red.)
  float fw = max(fwidth(value), 1e-30);
  float grad = max(length(vec2(dFdx(value), dFdy(value))), 1e-30);
  bool elevation = u_valueSource == 0;
  bool paper = elevation && u_fadingMode == 0;
  // Density fading: the smooth measure, continuous across triangles (fwidth
  // of a rough mesh would switch tiers per triangle). A field other than
  // elevation has no smooth gradient here: fwidth it is.
  float invPerPx = 1.0 / (elevation ? scale.x : fw);
  float invMeasure = 1.0 / (paper ? grad : fw);
  // Pixels per unit of half-thickness d, and (that / V0)^k.
  float bandPx = paper ? scale.y : (elevation ? scale.z : 1.0) * invMeasure;
  float vk = paper ? scale.w : pow(max(bandPx / u_fadeV0, 1e-12), u_fadeK);
  // Tiers 1-4 as a vec4 and tier 5 alone, without a loop or branches:
  // software GL (SwiftShader) paid a third of the frame for a loop indexing
  // the uniform arrays dynamically, and runs masked-off branches anyway.
  vec4 D = vec4(u_tierInterval[0], u_tierInterval[1], u_tierInterval[2], u_tierInterval[3]);
  vec4 o = vec4(u_tierOffset[0], u_tierOffset[1], u_tierOffset[2], u_tierOffset[3]);
  vec4 d = vec4(u_tierHalfWidth[0], u_tierHalfWidth[1], u_tierHalfWidth[2], u_tierHalfWidth[3]);
  vec4 dK = vec4(u_tierHalfWidthK[0], u_tierHalfWidthK[1], u_tierHalfWidthK[2], u_tierHalfWidthK[3]);
  vec4 spacing = vec4(u_tierSpacing[0], u_tierSpacing[1], u_tierSpacing[2], u_tierSpacing[3]);
  vec4 on = vec4(u_tierEnabled[0], u_tierEnabled[1], u_tierEnabled[2], u_tierEnabled[3]);
  vec4 W = isoTierWeights(value, D, o, d, dK, spacing, on, invPerPx, invMeasure, bandPx, vk);
  float W5 = isoTierWeights(value, vec4(u_tierInterval[4]), vec4(u_tierOffset[4]), vec4(u_tierHalfWidth[4]),
                            vec4(u_tierHalfWidthK[4]), vec4(u_tierSpacing[4]), vec4(u_tierEnabled[4]),
                            invPerPx, invMeasure, bandPx, vk).x;
  // Coarser tiers draw over finer ones: 5, 4, ..., 1.
  color = vec4(mix(color.rgb, u_tierColor[4], W5), mix(color.a, 1.0, W5));
  color = vec4(mix(color.rgb, u_tierColor[3], W.w), mix(color.a, 1.0, W.w));
  color = vec4(mix(color.rgb, u_tierColor[2], W.z), mix(color.a, 1.0, W.z));
  color = vec4(mix(color.rgb, u_tierColor[1], W.y), mix(color.a, 1.0, W.y));
  color = vec4(mix(color.rgb, u_tierColor[0], W.x), mix(color.a, 1.0, W.x));
  return color;
}
