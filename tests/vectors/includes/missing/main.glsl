#version 300 es
#include <present>
void main() {}
