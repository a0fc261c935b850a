#include "stiffscope/acquisition/acquisition.hpp"
