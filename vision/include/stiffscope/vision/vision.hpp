// vision: target definitions and the sub-pixel four-circle detector. Depends on none of ours.
#pragma once
