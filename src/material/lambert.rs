//! Placeholder: the materials work replaces this file.
