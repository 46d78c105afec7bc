// Five contour tiers (shading.md 3-5): smoothed lines, gradient compensation,
// visibility fading (paper or screen mode), density and level-of-detail fading.
// Needs u_projectionMatrix, u_dataToView, u_exaggeration, u_valueSource declared
// by the including stage.
uniform float u_tierEnabled[5];
uniform float u_tierInterval[5];
uniform float u_tierOffset[5];
uniform float u_tierHalfWidth[5];
uniform float u_tierHalfWidthK[5];  // u_tierHalfWidth^u_fadeK, so no pow per tier
uniform vec3 u_tierColor[5];
uniform float u_smoothing;
uniform float u_gradientExponent;
uniform int u_fadingMode;       // 0 paper, 1 screen
uniform float u_fadeV0;        // pixels
uniform float u_fadeK;
uniform vec3 u_density;         // (enabled, minPx, maxPx)
uniform vec2 u_lodFade;         // (start, end) as fractions of the interval
uniform float u_tileError;
uniform vec2 u_viewport;

// Pixels on screen per unit of view-space length along w, at view-space point
// p: the paper's projection of P and Q = P + L w to normalised device
// coordinates, for orthographic and perspective alike. L is a small fraction
// of the depth so that aQ - aP keeps float32 precision, and the result is
// scaled back linearly (the band offsets are small against the depth).
float isoPixelsPerUnit(vec3 p, vec3 w) {
  float L = max(length(p), 1e-3) * 1e-3 / max(length(w), 1e-30);
  vec4 sP = u_projectionMatrix * vec4(p, 1.0);
  vec4 sQ = sP + L * (u_projectionMatrix * vec4(w, 0.0));  // = M (P + L w)
  vec2 aP = sP.xy / sP.w;
  vec2 aQ = sQ.xy / sQ.w;
  return length((aQ - aP) * 0.5 * u_viewport) / L;
}

// Composes the tiers 5 -> 1 over a premultiplied colour. n: unit data-frame
// smooth normal; nFace: the triangle's own (true slope); viewPos: view-space
// position. Must be called in uniform control flow (it takes derivatives).
vec4 isoContours(vec4 color, float value, vec3 n, vec3 nFace, vec3 viewPos) {
  float fw = max(fwidth(value), 1e-30);
  float nz = clamp(n.z, -1.0, 1.0);
  float sin2 = max(1.0 - nz * nz, 0.0);
  float sinT = max(sqrt(sin2), 1e-4);
  // Uphill unit direction in the surface, across the lines: -(n x (n x z)).
  vec3 across = sin2 > 1e-8 ? (vec3(0.0, 0.0, 1.0) - nz * n) / sqrt(sin2) : vec3(0.0, 1.0, 0.0);
  vec3 w = u_dataToView * vec3(across.xy, across.z * u_exaggeration);
  // Density fading: value change per pixel across the lines from the smooth
  // normal and the projection, continuous across triangles (fwidth of a
  // rough mesh would switch tiers per triangle). A field other than
  // elevation has no smooth gradient here: fwidth it is.
  float perPx = u_valueSource == 0 ? sinT / max(isoPixelsPerUnit(viewPos, w), 1e-30) : fw;
  // The band itself lies on the triangle: its size on screen follows the
  // triangle's own gradient (exact for a linear h), and so does d_g.
  float perPxFace = max(length(vec2(dFdx(value), dFdy(value))), 1e-30);
  float measure = u_fadingMode == 0 ? perPxFace : fw;
  float nzF = clamp(nFace.z, -1.0, 1.0);
  float slopeTerm = u_valueSource == 0 ? pow(max(1.0 - nzF * nzF, 1e-12), u_gradientExponent) : 1.0;
  float invPerPx = 1.0 / perPx;
  // V_i = d_i slopeTerm / (measure V0), so V_i^k = d_i^k * vk: one pow per
  // fragment instead of one per tier (the contours must stay cheap).
  float vk = pow(max(slopeTerm / (measure * u_fadeV0), 1e-12), u_fadeK);
  float minHalf = 0.5 * measure;
  for (int i = 4; i >= 0; --i) {
    if (u_tierEnabled[i] < 0.5) continue;
    float D = u_tierInterval[i];
    // A line is only as right as the tile under it.
    float fade = 1.0 - smoothstep(u_lodFade.x * D, u_lodFade.y * D, u_tileError);
    if (u_density.x > 0.5) fade *= smoothstep(u_density.y, u_density.z, D * invPerPx);
    if (fade <= 0.0) continue;
    float dg = u_tierHalfWidth[i] * slopeTerm;               // gradient compensation
    // V^k, V = |aQ - aP| / V0 with Q on the band's edge: the band's
    // half-width on screen in pixels (not NDC, so that a thumbnail and a
    // full-screen view show lines of the same weight) over V0.
    float Vk = max(u_tierHalfWidthK[i] * vk, 1e-12);
    float dEff = dg / Vk;
    float weight = min(1.0, Vk) * fade;
    // A line thinner than a pixel is drawn one pixel wide with its coverage
    // as weight, so it neither vanishes between pixel centres nor aliases.
    if (dEff < minHalf) {
      weight *= dEff / minHalf;
      dEff = minHalf;
    }
    // Smoothing s, never under one pixel: anti-aliasing at any zoom.
    float s = max(u_smoothing * dEff, measure);
    float x = value - u_tierOffset[i];
    float r = x - D * round(x / D);
    float W = (1.0 - smoothstep(dEff - 0.5 * s, dEff + 0.5 * s, abs(r))) * weight;
    color = vec4(mix(color.rgb, u_tierColor[i], W), mix(color.a, 1.0, W));
  }
  return color;
}
