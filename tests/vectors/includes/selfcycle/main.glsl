#version 300 es
#include <self>
