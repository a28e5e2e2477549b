//! `sgreg-weights`: the trained int8 node encoder and label table, as data read without
//! allocation.
//!
//! Not yet populated: the versioned, hashed weights format and the trained model arrive with the
//! learned encoder (issue 7). Until then the core matches nodes with its training-free
//! descriptor (`sgreg_core::matching::Descriptors`), and this crate exports nothing.
#![no_std]
#![forbid(unsafe_code)]
