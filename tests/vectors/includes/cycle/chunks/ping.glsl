float ping;
#include <pong>
