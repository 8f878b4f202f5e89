// The dashboard's page and the uPlot library (services/marths/dashboard/www),
// built into the binary (cmake/embed_assets.cmake).
#pragma once

namespace marths::launcher::assets {
extern const char* const kIndexHtml;
extern const char* const kUplotJs;
extern const char* const kUplotCss;
extern const char* const kUplotLicense;
}  // namespace marths::launcher::assets
