#include <self>
