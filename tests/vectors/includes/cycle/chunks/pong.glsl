float pong;
#include <ping>
