#include "stiffscope/vision/vision.hpp"
