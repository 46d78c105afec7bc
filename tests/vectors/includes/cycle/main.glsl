#version 300 es
#include <ping>
