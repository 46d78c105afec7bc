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
  return albedo * (u_ambient + (1.0 - u_ambient) * diffuse) + vec3(spec);
}
