#version 300 es
// top
#include <a>
void main() {}
