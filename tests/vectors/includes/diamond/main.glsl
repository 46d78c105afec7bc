#version 300 es
#include <left>
#include <right>
void main() {}
