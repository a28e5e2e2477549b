//! The learned node encoder on the host: vocabulary, examples, the float model in candle, its
//! training and its int8 quantization into an `sgreg-weights` file.

pub mod compare;
pub mod dataset;
pub mod geometry_table;
pub mod net;
pub mod quantize;
pub mod run;
pub mod train;
pub mod vocab;
