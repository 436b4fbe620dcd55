//! The vision system (paper, Section II.B): finds the platform's pattern in the camera image and
//! turns corner correspondences into the camera's pose in the platform frame, with a covariance.
//! Frames: image pixels (u right, v down); camera = OpenCV axes; platform frame.
