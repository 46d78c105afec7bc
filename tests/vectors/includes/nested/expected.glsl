#version 300 es
// top
float a1;
float c;
float b;
float a2;
void main() {}
