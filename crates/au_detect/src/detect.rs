//! Face detection with MediaPipe's short-range BlazeFace (`face_detector.tflite`): SSD anchors,
//! box and keypoint decoding, and weighted non-maximum suppression, with MediaPipe's settings.

/// An SSD anchor: centre and size, normalised to the network input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anchor {
    /// Centre x.
    pub x: f32,
    /// Centre y.
    pub y: f32,
    /// Width (1 with fixed anchor sizes).
    pub w: f32,
    /// Height.
    pub h: f32,
}

/// Settings of the anchor generator (MediaPipe's `SsdAnchorsCalculatorOptions`).
#[derive(Debug, Clone, PartialEq)]
pub struct AnchorOptions {
    /// Network input size (height, width), pixels. Default 128 x 128.
    pub input_size: [usize; 2],
    /// Smallest anchor scale. Default 0.1484375.
    pub min_scale: f32,
    /// Largest anchor scale. Default 0.75.
    pub max_scale: f32,
    /// Offset of anchor centres within a cell. Default 0.5.
    pub offset: f32,
    /// Strides of the feature maps. Default 8, 16, 16, 16.
    pub strides: Vec<usize>,
    /// Aspect ratios. Default 1.
    pub aspect_ratios: Vec<f32>,
    /// Aspect ratio of the extra interpolated anchor per layer (0: none). Default 1.
    pub interpolated_scale_aspect_ratio: f32,
    /// Every anchor has size 1 (the regressors carry the size). Default true.
    pub fixed_anchor_size: bool,
}

impl Default for AnchorOptions {
    fn default() -> Self {
        Self {
            input_size: [128, 128],
            min_scale: 0.148_437_5,
            max_scale: 0.75,
            offset: 0.5,
            strides: vec![8, 16, 16, 16],
            aspect_ratios: vec![1.0],
            interpolated_scale_aspect_ratio: 1.0,
            fixed_anchor_size: true,
        }
    }
}

fn scale_at(min: f32, max: f32, index: usize, count: usize) -> f32 {
    if count == 1 {
        (min + max) * 0.5
    } else {
        min + (max - min) * index as f32 / (count - 1) as f32
    }
}

/// The anchors, in the order the network's outputs are laid out (896 for the defaults).
pub fn anchors(o: &AnchorOptions) -> Vec<Anchor> {
    let n = o.strides.len();
    let mut out = Vec::new();
    let mut layer = 0;
    while layer < n {
        let mut sizes = Vec::new();
        let mut last = layer;
        while last < n && o.strides[last] == o.strides[layer] {
            let scale = scale_at(o.min_scale, o.max_scale, last, n);
            for &ar in &o.aspect_ratios {
                sizes.push((scale / ar.sqrt(), scale * ar.sqrt()));
            }
            if o.interpolated_scale_aspect_ratio > 0.0 {
                let next = if last == n - 1 {
                    1.0
                } else {
                    scale_at(o.min_scale, o.max_scale, last + 1, n)
                };
                let s = (scale * next).sqrt();
                let ar = o.interpolated_scale_aspect_ratio;
                sizes.push((s / ar.sqrt(), s * ar.sqrt()));
            }
            last += 1;
        }
        let stride = o.strides[layer];
        let (fh, fw) = (
            o.input_size[0].div_ceil(stride),
            o.input_size[1].div_ceil(stride),
        );
        for y in 0..fh {
            for x in 0..fw {
                for &(h, w) in &sizes {
                    out.push(Anchor {
                        x: (x as f32 + o.offset) / fw as f32,
                        y: (y as f32 + o.offset) / fh as f32,
                        w: if o.fixed_anchor_size { 1.0 } else { w },
                        h: if o.fixed_anchor_size { 1.0 } else { h },
                    });
                }
            }
        }
        layer = last;
    }
    out
}

/// A detected face, normalised to the image (x right, y down, both in [0, 1] inside it).
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Left edge.
    pub xmin: f32,
    /// Top edge.
    pub ymin: f32,
    /// Width.
    pub width: f32,
    /// Height.
    pub height: f32,
    /// The six keypoints: the eye on the image's left (the subject's right), the other eye, nose
    /// tip, mouth centre, and the two ear tragions.
    pub keypoints: [[f32; 2]; 6],
    /// Confidence in [0, 1].
    pub score: f32,
}

/// Decoding settings (MediaPipe's `TensorsToDetectionsCalculatorOptions` for the face detector).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecodeOptions {
    /// Scale of the regressed coordinates (the input size). Default 128.
    pub scale: f32,
    /// Raw scores are clipped to +-this before the sigmoid. Default 100.
    pub score_clip: f32,
    /// Detections below this confidence are dropped. Default 0.5.
    pub min_score: f32,
    /// Overlap (intersection over union) above which detections merge. Default 0.5 (the
    /// face detector's `min_suppression_threshold`).
    pub min_suppression_iou: f32,
}

impl Default for DecodeOptions {
    fn default() -> Self {
        Self {
            scale: 128.0,
            score_clip: 100.0,
            min_score: 0.5,
            min_suppression_iou: 0.5,
        }
    }
}

/// Decodes the network's outputs (`regressors` `[896, 16]`, `classificators` `[896]`) into
/// detections in network-input coordinates, before non-maximum suppression.
pub fn decode(
    regressors: &[f32],
    scores: &[f32],
    anchors: &[Anchor],
    o: &DecodeOptions,
) -> Vec<Detection> {
    let mut out = Vec::new();
    for (i, a) in anchors.iter().enumerate() {
        let Some(&raw) = scores.get(i) else { break };
        let score = 1.0 / (1.0 + (-raw.clamp(-o.score_clip, o.score_clip)).exp());
        if score < o.min_score {
            continue;
        }
        let r = &regressors[i * 16..i * 16 + 16];
        let (cx, cy) = (r[0] / o.scale * a.w + a.x, r[1] / o.scale * a.h + a.y);
        let (w, h) = (r[2] / o.scale * a.w, r[3] / o.scale * a.h);
        let keypoints = std::array::from_fn(|k| {
            [
                r[4 + 2 * k] / o.scale * a.w + a.x,
                r[5 + 2 * k] / o.scale * a.h + a.y,
            ]
        });
        out.push(Detection {
            xmin: cx - w / 2.0,
            ymin: cy - h / 2.0,
            width: w,
            height: h,
            keypoints,
            score,
        });
    }
    out
}

fn iou(a: &Detection, b: &Detection) -> f32 {
    let x0 = a.xmin.max(b.xmin);
    let y0 = a.ymin.max(b.ymin);
    let x1 = (a.xmin + a.width).min(b.xmin + b.width);
    let y1 = (a.ymin + a.height).min(b.ymin + b.height);
    let inter = (x1 - x0).max(0.0) * (y1 - y0).max(0.0);
    let union = a.width * a.height + b.width * b.height - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// Weighted non-maximum suppression: the strongest detection takes every remaining one that
/// overlaps it by more than `min_iou`, and its box and keypoints become their score-weighted
/// mean; it keeps its own score. The strongest is always in its own cluster, whatever its
/// overlap with itself (none for an empty box, or a `min_iou` of 1 or NaN), so each pass takes
/// at least one detection out.
pub fn weighted_nms(mut dets: Vec<Detection>, min_iou: f32) -> Vec<Detection> {
    dets.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut out = Vec::new();
    while !dets.is_empty() {
        let top = dets.remove(0);
        let (mut cluster, rest): (Vec<Detection>, Vec<Detection>) =
            dets.into_iter().partition(|d| iou(&top, d) > min_iou);
        dets = rest;
        cluster.insert(0, top.clone());
        let total: f32 = cluster.iter().map(|d| d.score).sum();
        let mut m = top.clone();
        let avg = |f: &dyn Fn(&Detection) -> f32| {
            cluster.iter().map(|d| f(d) * d.score).sum::<f32>() / total
        };
        m.xmin = avg(&|d| d.xmin);
        m.ymin = avg(&|d| d.ymin);
        m.width = avg(&|d| d.width);
        m.height = avg(&|d| d.height);
        for k in 0..6 {
            m.keypoints[k] = [avg(&|d| d.keypoints[k][0]), avg(&|d| d.keypoints[k][1])];
        }
        out.push(m);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_range_anchors() {
        let a = anchors(&AnchorOptions::default());
        assert_eq!(a.len(), 896);
        assert_eq!(
            a[0],
            Anchor {
                x: 0.5 / 16.0,
                y: 0.5 / 16.0,
                w: 1.0,
                h: 1.0
            }
        );
        assert_eq!(a[1], a[0], "two anchors per cell on the first layer");
        assert_eq!(a[512].x, 0.5 / 8.0);
        assert_eq!(a[895].x, 7.5 / 8.0);
    }

    fn detection(xmin: f32, width: f32, score: f32) -> Detection {
        Detection {
            xmin,
            ymin: 0.1,
            width,
            height: width,
            keypoints: [[xmin, 0.1]; 6],
            score,
        }
    }

    /// Boxes that overlap merge into a score-weighted mean; a box with no area, and a threshold
    /// no overlap exceeds (1, NaN), leave every detection on its own. Each of these looped
    /// forever, allocating, when the strongest had to overlap itself to leave the list.
    #[test]
    fn weighted_nms_merges_overlaps_and_ends_on_empty_boxes_and_any_threshold() {
        let merged = weighted_nms(
            vec![detection(0.1, 0.2, 0.9), detection(0.11, 0.2, 0.6)],
            0.5,
        );
        assert_eq!(merged.len(), 1);
        assert!((merged[0].xmin - (0.1 * 0.9 + 0.11 * 0.6) / 1.5).abs() < 1e-6);
        assert_eq!(merged[0].score, 0.9);
        let empty = weighted_nms(
            vec![detection(0.3, 0.0, 0.8), detection(0.3, 0.0, 0.7)],
            0.5,
        );
        assert_eq!(empty.len(), 2);
        for min_iou in [1.0, f32::NAN, 2.0] {
            let kept = weighted_nms(
                vec![detection(0.1, 0.2, 0.9), detection(0.12, 0.2, 0.8)],
                min_iou,
            );
            assert_eq!(kept.len(), 2, "{min_iou}");
        }
    }
}
