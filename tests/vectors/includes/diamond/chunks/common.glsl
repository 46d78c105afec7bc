const float COMMON = 1.0;
