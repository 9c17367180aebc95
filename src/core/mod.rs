//! The radiosity method, independent of any engine: plain Rust and `glam`.
//!
//! Data flows one way: [`scene`] (validated polygons, [`lights`]) → [`patches`] (surfaces cut
//! along their contacts by [`cuts`], then into patches that shoot and elements that receive;
//! [`coincident`] finds faces drawn on other faces; [`refine`] splits elements where light changes, helped by [`contact`] and [`sealing`]) → [`formfactor`] (the [`dome`] and its 2D tree [`kdtree`], the hemicube, ray
//! casting; receivers found through [`visibility`]) → [`solver`] (progressive refinement) →
//! per-element radiosity → [`field`] (continuous over each surface, read at any point).
//! [`pair`] measures one shooter–receiver form factor for the CLI and the tests; [`geometry`]
//! and [`image`] hold the math every stage shares.

pub mod coincident;
pub mod contact;
pub mod cuts;
pub mod dome;
pub mod field;
pub mod formfactor;
pub mod geometry;
pub mod image;
pub mod kdtree;
pub mod lights;
pub mod pair;
pub mod patches;
pub mod refine;
pub mod scene;
pub mod sealing;
pub mod solver;
pub mod visibility;
