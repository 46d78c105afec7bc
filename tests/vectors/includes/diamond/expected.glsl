#version 300 es
const float COMMON = 1.0;
float left;
// #include <common> (already included)
float right;
void main() {}
