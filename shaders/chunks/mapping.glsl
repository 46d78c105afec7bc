// Hypsometric tint: value -> LUT index t in [0, 1] -> colour (shading.md 2).
uniform int u_mapping;          // 0 linear, 1 atan, 2 histogram, 3 absolute
uniform float u_mappingPower;   // p
uniform vec2 u_mappingScale;    // H (sea, land), > 0
uniform float u_histCdf[64];    // signed side-CDF a(v), uniform samples over u_histRange
uniform vec2 u_histRange;
uniform float u_tintBreaks[21]; // absolute: v at a = -1, -0.9, ..., 1 (metres from sea level)
uniform vec3 u_lut[20];         // 10 bathymetric, then 10 hypsometric entries
uniform int u_lutStepped;

const float ISO_PI = 3.14159265358979;

// Signed side-normalised value a in [-1, 1] before the power.
float isoSideValue(float v) {
  float H = v < 0.0 ? u_mappingScale.x : u_mappingScale.y;
  if (u_mapping == 1) return (2.0 / ISO_PI) * atan(v / H);
  if (u_mapping == 3) {
    // Fixed heights per band: LUT entry i spans [u_tintBreaks[i], u_tintBreaks[i + 1]).
    float a = v < u_tintBreaks[0] ? -1.0 : 1.0;
    for (int i = 0; i < 20; i++) {
      float lo = u_tintBreaks[i];
      float hi = u_tintBreaks[i + 1];
      if (v >= lo && v < hi) a = (float(i) + (v - lo) / (hi - lo)) / 10.0 - 1.0;
    }
    return a;
  }
  if (u_mapping == 2) {
    float x = clamp((v - u_histRange.x) / max(u_histRange.y - u_histRange.x, 1e-30), 0.0, 1.0) * 63.0;
    int i0 = int(floor(x));
    int i1 = min(i0 + 1, 63);
    float a = mix(u_histCdf[i0], u_histCdf[i1], x - float(i0));
    // Interpolation across the sea/land sample must not move the shore line.
    return v < 0.0 ? min(a, 0.0) : max(a, 0.0);
  }
  return clamp(v / H, -1.0, 1.0);
}

float isoLutIndex(float v) {
  float a = isoSideValue(v);
  float t = 0.5 + 0.5 * sign(a) * pow(abs(a), u_mappingPower);
  // Land owns t = 0.5 exactly; sea never reaches it, so the shore stays at h = 0.
  return v < 0.0 ? min(t, 0.4999) : max(t, 0.5);
}

vec3 isoLut(float t) {
  if (u_lutStepped == 1) return u_lut[clamp(int(floor(t * 20.0)), 0, 19)];
  // Interpolate between entry centres, within one side only (no blue-green blend).
  float lo = t < 0.5 ? 0.0 : 10.0;
  float x = clamp(t * 20.0 - 0.5, lo, lo + 9.0);
  int i0 = int(floor(x));
  int i1 = min(i0 + 1, int(lo) + 9);
  return mix(u_lut[i0], u_lut[i1], x - float(i0));
}
