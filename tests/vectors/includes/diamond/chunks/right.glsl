#include <common>
float right;
