// Screen scale of the contour bands, per vertex (shading.md 4-5): smooth
// normals and per-vertex slopes make it continuous across triangles, and per
// vertex it costs a fraction of what it cost per fragment (the contours must
// stay cheap). Needs u_projectionMatrix, u_dataToView, u_exaggeration declared.
uniform vec2 u_viewport;
uniform float u_gradientExponent;
uniform int u_fadingMode;       // 0 paper, 1 screen, 2 map
uniform float u_fadeV0;         // pixels
uniform float u_fadeK;
uniform float u_viewSlope;      // the view's slope density fading judges from; < 0: none

// Pixels on screen of the view-space displacement w at view-space point p:
// the paper's projection of P and Q = P + L w to normalised device
// coordinates, for orthographic and perspective alike. L is a small fraction
// of the depth so that aQ - aP keeps float32 precision, and the result is
// scaled back linearly (the band offsets are small against the depth).
float isoPixelsPerUnit(vec3 p, vec3 w) {
  float L = max(length(p), 1e-3) * 1e-3 / max(length(w), 1e-30);
  vec4 sP = u_projectionMatrix * vec4(p, 1.0);
  vec4 sQ = sP + L * (u_projectionMatrix * vec4(w, 0.0));  // = M (P + L w)
  // A vertex behind a perspective camera still gets a finite scale.
  float wP = max(abs(sP.w), 1e-6);
  float wQ = max(abs(sQ.w), 1e-6);
  return length((sQ.xy / wQ - sP.xy / wP) * 0.5 * u_viewport) / L;
}

// (perPx, bandPx, slopeTerm, vk) for a smooth data-frame normal n, the
// largest slope (rise over run) of the vertex's triangles, at view position p:
//   perPx     value change per pixel across the lines, at the larger of the
//             two slopes (density fading): never below what the steepest
//             triangle at the vertex places, so that lines fade before they
//             crowd into blobs, and continuous across triangle edges;
//   slopeTerm (1 - n_z^2)^g, gradient compensation: d_g = d * slopeTerm;
//   bandPx    pixels per unit of d, paper mode: d_g over the smooth normal's
//             value change per pixel (with g = 0.5, d is a ground width);
//   vk        (bandPx / V0)^k, so that V_i^k = d_i^k * vk.
vec4 isoContourScale(vec3 n, float slope, vec3 p) {
  float nz = clamp(n.z, -1.0, 1.0);
  float sin2 = max(1.0 - nz * nz, 0.0);
  float sinT = max(sqrt(sin2), 1e-4);
  // Uphill horizontal direction, across the lines (north where the normal is vertical).
  vec2 up = sin2 > 1e-8 ? -n.xy / sqrt(sin2) : vec2(0.0, 1.0);
  float tanN = sinT / max(abs(nz), 1e-4);
  float tanC = max(tanN, slope);
  // A run of 1 along `up` rises by tan: its pixels on screen, exaggeration applied.
  float perPxN = tanN / max(isoPixelsPerUnit(p, u_dataToView * vec3(up, tanN * u_exaggeration)), 1e-30);
  float perPx = tanC / max(isoPixelsPerUnit(p, u_dataToView * vec3(up, tanC * u_exaggeration)), 1e-30);
  float slopeTerm = pow(max(sin2, 1e-12), u_gradientExponent);
  float bandPx = slopeTerm / perPxN;
  return vec4(perPx, bandPx, slopeTerm, pow(max(bandPx / u_fadeV0, 1e-12), u_fadeK));
}

// Pixels on screen per unit of value across the lines at view-space point p,
// for the slope u_viewSlope along the smooth normal's uphill direction: the
// view decides how steep (one number for the whole view, so a tier fades as
// a whole), the vertex only which way the ground faces the camera (in the
// map view that changes nothing; in 3D a slope facing the camera spreads
// its lines, one seen edge-on crowds them). < 0 where u_viewSlope is unknown.
float isoViewPixelsPerValue(vec3 n, vec3 p) {
  if (u_viewSlope < 0.0) return -1.0;
  float nz = clamp(n.z, -1.0, 1.0);
  float sin2 = max(1.0 - nz * nz, 0.0);
  vec2 up = sin2 > 1e-8 ? -n.xy / sqrt(sin2) : vec2(0.0, 1.0);
  float s = max(u_viewSlope, 1e-6);
  return isoPixelsPerUnit(p, u_dataToView * vec3(up, s * u_exaggeration)) / s;
}
