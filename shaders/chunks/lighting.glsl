// Blinn-Phong with separate shininess and specular for water and land (shading.md 6).
uniform vec3 u_lightDirection;  // towards the light, view space, unit
uniform float u_ambient;
uniform vec2 u_shininess;       // (water, land)
uniform vec2 u_specular;        // (water, land)

// n: unit view-space normal of the drawn (exaggerated) surface;
// viewDir: unit vector towards the eye; water: below sea level.
vec3 isoLight(vec3 albedo, vec3 n, vec3 viewDir, bool water) {
  // Two-sided: a surface seen from below (overhangs, flipped winding) is lit too.
  if (dot(n, viewDir) < 0.0) n = -n;
  float diffuse = max(dot(n, u_lightDirection), 0.0);
  vec3 halfway = normalize(u_lightDirection + viewDir);
  float shininess = water ? u_shininess.x : u_shininess.y;
  float strength = water ? u_specular.x : u_specular.y;
  float spec = diffuse > 0.0 ? strength * pow(max(dot(n, halfway), 0.0), shininess) : 0.0;
  vec3 lit = albedo * (u_ambient + (1.0 - u_ambient) * diffuse);
  if (water) {
    // Water shines in its own hue, never towards white (white is the highest
    // land colour: white streaks on a steep sea floor read as snow). The
    // highlight moves the colour at most `strength` of the way to the tint
    // at full brightness.
    vec3 shine = albedo / max(max(albedo.r, max(albedo.g, albedo.b)), 1e-3);
    return mix(lit, shine, clamp(spec, 0.0, 1.0));
  }
  return lit + vec3(spec);
}
