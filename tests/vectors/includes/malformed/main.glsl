#version 300 es
#include "quoted"
