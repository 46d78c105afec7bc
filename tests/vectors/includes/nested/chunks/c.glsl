float c;
