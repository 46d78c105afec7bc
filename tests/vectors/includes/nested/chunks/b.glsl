  #include <c>
float b;
