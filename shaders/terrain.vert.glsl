#version 300 es
// Terrain program, vertex stage (contract 5). Only the #version line may be
// changed by a renderer; everything else is shared by browser and server.
precision highp float;
precision highp int;

in vec3 a_position;   // glTF POSITION as stored (normalized: 0..1, y up)
in vec3 a_normal;     // smooth unit normal, data frame (z up), unexaggerated
in float a_field;     // selected scalar field as stored
in float a_slope;     // largest slope (rise over run) of the vertex's triangles; 0 if unknown

uniform mat4 u_modelViewMatrix;   // a_position -> view, exaggeration included
uniform mat4 u_projectionMatrix;
uniform float u_hScale;           // h = u_hScale * a_position.y + u_hOffset
uniform float u_hOffset;
uniform int u_valueSource;        // 0: elevation, 1: field
uniform float u_fieldScale;
uniform float u_fieldOffset;
uniform mat3 u_dataToView;
uniform float u_exaggeration;
uniform int u_contours;

#include <contour_scale>

out vec3 v_viewPosition;
out vec3 v_normal;
out float v_value;
out float v_h;
out vec4 v_contourScale;  // isoContourScale: (perPx, bandPx, slopeTerm, vk)
out float v_viewPx;       // isoViewPixelsPerValue

void main() {
  vec4 viewPosition = u_modelViewMatrix * vec4(a_position, 1.0);
  v_viewPosition = viewPosition.xyz;
  // The normal stays in the data frame: gradient compensation needs the true
  // slope, and the fragment stage applies exaggeration only for lighting.
  v_normal = a_normal;
  // h from a tile-local affine computed in float64 on the CPU, never from a
  // float32 world matrix (3,260,000 m in float32 has a 0.25 m step).
  v_h = u_hScale * a_position.y + u_hOffset;
  v_value = u_valueSource == 0 ? v_h : u_fieldScale * a_field + u_fieldOffset;
  v_contourScale = u_contours == 1 ? isoContourScale(a_normal, a_slope, viewPosition.xyz) : vec4(1.0);
  v_viewPx = u_contours == 1 && u_valueSource == 0 ? isoViewPixelsPerValue(a_normal, viewPosition.xyz) : -1.0;
  gl_Position = u_projectionMatrix * viewPosition;
}
