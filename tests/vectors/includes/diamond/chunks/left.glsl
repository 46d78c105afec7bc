#include <common>
float left;
