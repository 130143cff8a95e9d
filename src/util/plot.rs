//! Shared plotting setup for the PNG figures (plotters with ab_glyph needs
//! a TrueType font registered once per process).

/// Registers DejaVu Sans (fonts-dejavu-core) as "sans-serif", once.
pub fn ensure_font() -> Result<(), String> {
    use plotters::style::FontStyle;
    static FONT: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    FONT.get_or_init(|| {
        let candidates =
            ["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf"];
        let bytes = candidates.iter().find_map(|p| std::fs::read(p).ok()).ok_or("no TrueType font found (install fonts-dejavu-core)")?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| "cannot load the font".to_string())
    })
    .clone()
}
