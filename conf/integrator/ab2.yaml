# Second-order Adams-Bashforth + trapezoidal rule (chapter 4).
name: ab2
sliding: literal
skin: 0.3
