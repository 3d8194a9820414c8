"""Node processes started, watched and stopped; one run over DDS."""
