"""Node processes started, watched and stopped: the bringup's runs over DDS, its probe."""
