# Third-order Gear predictor-corrector (chapter 6).
name: gear3
sliding: literal
skin: 0.3
