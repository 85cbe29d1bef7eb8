#include "rackdet/track/tracker.h"
