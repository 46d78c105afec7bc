#version 300 es
// Terrain program, fragment stage: everything of ../shared/docs/shading.md.
precision highp float;
precision highp int;

uniform mat4 u_projectionMatrix;
uniform mat3 u_dataToView;
uniform float u_exaggeration;
uniform int u_valueSource;
uniform int u_contours;
uniform float u_opacity;

#include <mapping>
#include <lighting>
#include <contours>

in vec3 v_viewPosition;
in vec3 v_normal;
in float v_value;
in float v_h;
in vec4 v_contourScale;
in float v_viewPx;

out vec4 o_color;

void main() {
  vec3 n = normalize(v_normal);
  vec3 tint = isoLut(isoLutIndex(v_value));
  // Relief shading sees the drawn surface: exaggeration steepens the normal
  // (inverse transpose of diag(1, 1, E)).
  vec3 nView = normalize(u_dataToView * vec3(n.xy, n.z / u_exaggeration));
  bool ortho = u_projectionMatrix[2][3] == 0.0;
  vec3 viewDir = ortho ? vec3(0.0, 0.0, 1.0) : normalize(-v_viewPosition);
  vec3 lit = isoLight(tint, nView, viewDir, v_h < 0.0);
  vec4 color = vec4(lit * u_opacity, u_opacity);  // premultiplied
  // Uniform branch: with contours off the tier loop costs nothing.
  if (u_contours == 1) color = isoContours(color, v_value, v_contourScale, v_viewPx);
  if (color.a <= 0.0) discard;  // contours only: keep depth clear between lines
  o_color = vec4(color.rgb / color.a, color.a);
}
