//! Unit tests of [`super`]: half-precision conversion, patch multiples and
//! config validation.

use super::weights::f16_to_f32;
use super::*;

#[test]
fn half_precision_conversion() {
    assert_eq!(f16_to_f32(0x3c00), 1.0);
    assert_eq!(f16_to_f32(0xc000), -2.0);
    assert_eq!(f16_to_f32(0x3555), 0.333_251_95);
    assert_eq!(f16_to_f32(0x7bff), 65504.0);
    assert_eq!(f16_to_f32(0x0001), 2f32.powi(-24));
    assert_eq!(f16_to_f32(0x8000).to_bits(), 0x8000_0000);
    assert!(f16_to_f32(0x7c00).is_infinite());
    assert!(f16_to_f32(0x7e00).is_nan());
}

#[test]
fn patch_multiples() {
    assert_eq!(patch_multiple(61, 14), 56);
    assert_eq!(patch_multiple(47, 14), 42);
    assert_eq!(patch_multiple(512, 14), 518);
    assert_eq!(patch_multiple(3, 14), 14);
    assert_eq!(patch_multiple(21, 14), 28);
    assert_eq!(patch_multiple(224, 14), 224);
}

#[test]
fn config_defaults_and_validation() {
    let s = Dinov2Config::vit_small_14();
    assert_eq!(s.mlp_hidden(), 1536);
    assert_eq!(s.position_grid(), 37);
    assert!(s.validate().is_ok());
    let bad = Dinov2Config { num_attention_heads: 5, ..s.clone() };
    assert!(bad.validate().is_err());
    let swiglu = Dinov2Config { use_swiglu_ffn: true, ..s };
    assert!(swiglu.validate().is_err());
}
