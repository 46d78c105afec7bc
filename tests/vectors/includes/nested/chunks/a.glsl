float a1;
#include <b>
float a2;
