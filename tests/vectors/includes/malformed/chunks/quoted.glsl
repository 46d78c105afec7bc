float quoted;
