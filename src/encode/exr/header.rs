//! The file's header: its channels in OpenEXR's name order, where each
//! channel's samples come from, the part's attributes (chromaticities of the
//! space, scan-line blocks of the method's height, increasing y).

use exr::prelude::*;

use super::{Compression as Method, ExrOptions, Layers, Precision};

/// Where a channel's samples come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Source {
    /// The beauty's channel `c` (R, G, B, A), in the file's space.
    Beauty(usize),
    /// A colour layer's channel `c`, in the file's space.
    Ambient(usize),
    Diffuse(usize),
    Specular(usize),
    /// The normal's component `c`.
    Normal(usize),
    /// The depth.
    Depth,
}

/// The file's channels in name order (as OpenEXR stores and sorts them:
/// byte order, so upper case before lower case).
pub(super) fn channel_list(layers: Layers) -> Vec<(&'static str, Source)> {
    let beauty = [
        ("R", Source::Beauty(0)),
        ("G", Source::Beauty(1)),
        ("B", Source::Beauty(2)),
        ("A", Source::Beauty(3)),
    ];
    /// Whether a layer is wanted, its channel names in component order, its source.
    type Triple = (bool, [&'static str; 3], fn(usize) -> Source);
    let triples: [Triple; 4] = [
        (
            layers.ambient,
            ["ambient.R", "ambient.G", "ambient.B"],
            Source::Ambient,
        ),
        (
            layers.diffuse,
            ["diffuse.R", "diffuse.G", "diffuse.B"],
            Source::Diffuse,
        ),
        (
            layers.specular,
            ["specular.R", "specular.G", "specular.B"],
            Source::Specular,
        ),
        (layers.normal, ["N.X", "N.Y", "N.Z"], Source::Normal),
    ];
    let mut list = beauty.to_vec();
    for (wanted, names, source) in triples {
        if wanted {
            list.extend(names.into_iter().enumerate().map(|(c, n)| (n, source(c))));
        }
    }
    if layers.depth {
        list.push(("Z", Source::Depth));
    }
    list.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
    list
}

pub(super) fn compression(method: Method) -> exr::compression::Compression {
    use exr::compression::Compression as C;
    match method {
        Method::None => C::Uncompressed,
        Method::Rle => C::RLE,
        Method::Zips => C::ZIP1,
        Method::Zip => C::ZIP16,
        Method::Piz => C::PIZ,
        Method::Pxr24 => C::PXR24,
    }
}

/// The one part's header: the channels in name order, scan-line blocks of
/// the method's height, increasing y, the space's chromaticities.
pub(super) fn headers(
    width: usize,
    height: usize,
    list: &[(&'static str, Source)],
    options: &ExrOptions,
) -> exr::meta::Headers {
    use exr::image::write::layers::WritableLayers;
    // Sample-free channels: the header needs only their names and types.
    let empty = |name: &str| {
        let samples = match options.precision {
            Precision::Float => FlatSamples::F32(Vec::new()),
            Precision::Half => FlatSamples::F16(Vec::new()),
        };
        AnyChannel::new(name, samples)
    };
    let encoding = Encoding {
        compression: compression(options.compression),
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let channels: SmallVec<[AnyChannel<FlatSamples>; 4]> =
        list.iter().map(|&(name, _)| empty(name)).collect();
    let layer = Layer::new(
        (width, height),
        LayerAttributes::default(),
        encoding,
        AnyChannels::sort(channels),
    );
    let mut attributes = ImageAttributes::new(IntegerBounds::from_dimensions((width, height)));
    attributes.chromaticities = Some(options.space.chromaticities());
    layer.infer_headers(&attributes)
}
