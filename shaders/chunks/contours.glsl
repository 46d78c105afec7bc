// Five contour tiers (shading.md 3-5): smoothed lines, gradient compensation,
// visibility fading (paper, screen or map mode), density, level-of-detail and
// precision fading. Needs u_projectionMatrix, u_dataToView, u_exaggeration,
// u_valueSource declared by the including stage; the vertex stage supplies
// isoContourScale and isoViewPixelsPerValue.
#include <contour_scale>
uniform float u_tierEnabled[5];
uniform float u_tierInterval[5];
uniform float u_tierOffset[5];
uniform float u_tierHalfWidth[5];
uniform float u_tierHalfWidthK[5];  // u_tierHalfWidth^u_fadeK, so no pow per tier
uniform float u_tierSpacing[5];     // distance to the nearest line of an interleaved tier
uniform float u_tierLinePx[5];      // map mode: half-width of the tier's lines, pixels
uniform vec3 u_tierColor[5];
uniform float u_smoothing;
uniform vec3 u_density;         // (enabled, minPx, maxPx)
uniform vec2 u_lodFade;         // (start, end) as fractions of the interval
uniform float u_tileError;

// Coverage 0..1 of up to four tiers at a fragment: interval D, offset o,
// half-width in pixels and weight per tier (from the fading mode), line
// spacing; invPerPx (smooth, conservative), invMeasure as in isoContours.
vec4 isoTierWeights(float value, vec4 D, vec4 o, vec4 halfPx, vec4 weight, vec4 spacing,
                    vec2 invPerPx, float invMeasure) {
  // A line thinner than a pixel is drawn one pixel wide with its coverage
  // as weight, so it neither vanishes between pixel centres nor aliases.
  weight *= min(vec4(1.0), 2.0 * halfPx);
  halfPx = max(halfPx, 0.5);
  // A line is only as right as the tile under it.
  weight *= 1.0 - smoothstep(u_lodFade.x * D, u_lodFade.y * D, vec4(u_tileError));
  // Density: a tier fades out as its lines (with those of the tiers it
  // interleaves with and yields to) crowd closer than maxPx..minPx on
  // screen, judged from the view's slope (one decision for the whole map,
  // fading only with the screen scale, as a 3D view recedes: a tier judged
  // from the local slope came and went in dashes along its lines where its
  // spacing sat near the threshold on rough ground), and where the
  // steepest triangle at hand brings them closer than 4..1 of their own
  // widths (judged from the conservative slope: lines never merge into
  // fills, on a coarse mesh's steep triangles or zoomed in alike; the band
  // spans two octaves of slope so that a line fades over a stretch of
  // rough ground rather than flickering with each triangle's slope).
  // (smoothstep is undefined for equal edges, which the view state allows.)
  float densityTop = max(u_density.z, u_density.y + 1e-6);
  weight *= u_density.x > 0.5
    ? smoothstep(vec4(u_density.y), vec4(densityTop), spacing * invPerPx.x)
      * smoothstep(vec4(1.0), vec4(4.0), spacing * invPerPx.y / (2.0 * halfPx))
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
vec4 isoContours(vec4 color, float value, vec4 scale, float viewPx) {
  // The bands lie on the triangle, where the value is linear: the distance of
  // a fragment to a level, in pixels, is |r| over the value's screen gradient,
  // exactly. (Compared in value units with a band sized from the smooth
  // normal, bands spread over whole flat triangles beside a steep vertex: the
  // coasts of coarse grids turned solid red.)
  float fw = max(fwidth(value), 1e-30);
  float grad = length(vec2(dFdx(value), dFdy(value)));
  bool elevation = u_valueSource == 0;
  bool paper = elevation && u_fadingMode == 0;
  bool map = u_fadingMode == 2;
  // Density fading: the view's slope (isoViewPixelsPerValue; else the
  // smooth normal's measure, bandPx = slopeTerm / perPx) and the
  // conservative one, each continuous across triangles (fwidth of a rough
  // mesh would switch tiers per triangle). A field other than elevation
  // has no smooth gradient here: fwidth it is.
  float invPerPxView = viewPx >= 0.0 ? viewPx : scale.y / max(scale.z, 1e-30);
  vec2 invPerPx = elevation ? vec2(invPerPxView, 1.0 / scale.x) : vec2(1.0 / fw);
  float invMeasure = 1.0 / (paper || map ? max(grad, 1e-30) : fw);
  // Pixels per unit of half-thickness d, and (that / V0)^k.
  float bandPx = paper ? scale.y : (elevation ? scale.z : 1.0) * invMeasure;
  float vk = paper ? scale.w : pow(max(bandPx / u_fadeV0, 1e-12), u_fadeK);
  // Precision: where float32 cannot tell the value from one pixel to the
  // next (a flat triangle: every fragment of a flat lying exactly on a level
  // is "on the line", and interpolation noise speckles it), the lines fade,
  // so that a flat on a level shows only its outline, drawn by the sloping
  // triangles around it. Full weight from four units in the last place of
  // the value per pixel (a line then sits within 1/4 px), none below two:
  // a 1 m DEM at 400 m keeps its lines on slopes above 2 % at 0.01 m/px.
  float ulp = 1.2e-7 * max(abs(value), 1e-3 * u_tierInterval[0]);
  float precise = smoothstep(2.0 * ulp, 4.0 * ulp, grad);
  // Tiers 1-4 as a vec4 and tier 5 alone, without a loop or branches:
  // software GL (SwiftShader) paid a third of the frame for a loop indexing
  // the uniform arrays dynamically, and runs masked-off branches anyway.
  vec4 D = vec4(u_tierInterval[0], u_tierInterval[1], u_tierInterval[2], u_tierInterval[3]);
  vec4 o = vec4(u_tierOffset[0], u_tierOffset[1], u_tierOffset[2], u_tierOffset[3]);
  vec4 d = vec4(u_tierHalfWidth[0], u_tierHalfWidth[1], u_tierHalfWidth[2], u_tierHalfWidth[3]);
  vec4 dK = vec4(u_tierHalfWidthK[0], u_tierHalfWidthK[1], u_tierHalfWidthK[2], u_tierHalfWidthK[3]);
  vec4 px = vec4(u_tierLinePx[0], u_tierLinePx[1], u_tierLinePx[2], u_tierLinePx[3]);
  vec4 spacing = vec4(u_tierSpacing[0], u_tierSpacing[1], u_tierSpacing[2], u_tierSpacing[3]);
  vec4 on = precise * vec4(u_tierEnabled[0], u_tierEnabled[1], u_tierEnabled[2], u_tierEnabled[3]);
  // Paper and screen: V^k, V = |aQ - aP| / V0 with Q on the band's edge, the
  // band's half-width on screen in pixels (not NDC, so that a thumbnail and
  // a full-screen view show lines of the same weight) over V0; d_eff = d_g / V^k.
  // Map: a fixed pixel weight per tier at every zoom, as a printed map.
  vec4 Vk = max(dK * vk, 1e-12);
  vec4 halfPx = map ? px : d * bandPx / Vk;
  vec4 weight = map ? on : on * min(vec4(1.0), Vk);
  vec4 W = isoTierWeights(value, D, o, halfPx, weight, spacing, invPerPx, invMeasure);
  float Vk5 = max(u_tierHalfWidthK[4] * vk, 1e-12);
  float halfPx5 = map ? u_tierLinePx[4] : u_tierHalfWidth[4] * bandPx / Vk5;
  float weight5 = precise * u_tierEnabled[4] * (map ? 1.0 : min(1.0, Vk5));
  float W5 = isoTierWeights(value, vec4(u_tierInterval[4]), vec4(u_tierOffset[4]), vec4(halfPx5),
                            vec4(weight5), vec4(u_tierSpacing[4]), invPerPx, invMeasure).x;
  // Coarser tiers draw over finer ones: 5, 4, ..., 1.
  color = vec4(mix(color.rgb, u_tierColor[4], W5), mix(color.a, 1.0, W5));
  color = vec4(mix(color.rgb, u_tierColor[3], W.w), mix(color.a, 1.0, W.w));
  color = vec4(mix(color.rgb, u_tierColor[2], W.z), mix(color.a, 1.0, W.z));
  color = vec4(mix(color.rgb, u_tierColor[1], W.y), mix(color.a, 1.0, W.y));
  color = vec4(mix(color.rgb, u_tierColor[0], W.x), mix(color.a, 1.0, W.x));
  return color;
}
